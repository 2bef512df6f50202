"""Swivel-angle estimation: reference swivel from the head target, offset from the wrist."""
