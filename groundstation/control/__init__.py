"""Control laws of the station: free-catenary flight, the box controller, the contact placements.

Pure functions and small stateful controllers (integrators); no I/O, no clock of their own.
"""
