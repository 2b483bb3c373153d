"""localbt/batch"""
