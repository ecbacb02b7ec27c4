"""Mocap input: the contract of a source of frames, which clocks the station."""

from groundstation.mocap.source import MocapSource

__all__ = ["MocapSource"]
