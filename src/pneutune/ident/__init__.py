"""pneutune.ident"""
