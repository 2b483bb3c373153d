"""localbt/generation"""
