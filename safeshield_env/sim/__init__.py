"""PyBullet simulation: the arm, the human's collision capsules, the contact monitor.

This is the only subpackage that imports PyBullet.
"""
