"""retargeting"""
