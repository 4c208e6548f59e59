"""How results show themselves: text and notebook displays, plots, animations and reports.

Functions here take result values and never compute physics.
"""
