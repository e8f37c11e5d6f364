"""The servo bus: a frame codec per protocol (pure functions) under one ServoBus on python-can.

A new servo protocol is one codec module here; :mod:`servobus` only needs its
encode / decode functions.
"""
