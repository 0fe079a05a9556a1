"""Dashboard: page routes and pure plotly figure builders."""
