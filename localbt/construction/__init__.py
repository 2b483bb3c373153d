"""localbt/construction"""
