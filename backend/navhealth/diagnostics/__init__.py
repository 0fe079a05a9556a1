"""Diagnosis of the navigation complex from forward innovations and smoother residuals."""

from .channels import ChannelStats, channel_statistics, window_means

__all__ = ["ChannelStats", "channel_statistics", "window_means"]
