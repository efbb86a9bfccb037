"""hsi: gesture-driven, decentralized human-swarm interaction."""

__version__ = "0.1.0"

GESTURES: tuple[str, ...] = ("C", "Fist", "L", "Ok", "Palm", "Peace", "None")
"""Every label the classifier can name; "None" means no hand (or nothing recognisable)."""
