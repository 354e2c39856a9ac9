"""pneutune.runtime"""
