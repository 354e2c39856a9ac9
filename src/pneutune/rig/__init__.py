"""pneutune.rig"""
