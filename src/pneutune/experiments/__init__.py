"""pneutune.experiments"""
