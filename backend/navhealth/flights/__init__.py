"""Uploaded flights, their analysis jobs, and the stored results of each analysis."""
