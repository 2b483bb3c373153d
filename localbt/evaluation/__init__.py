"""localbt/evaluation"""
