"""hsi: gesture-driven, decentralized human-swarm interaction."""

from typing import Literal, get_args

__version__ = "0.1.0"

Gesture = Literal["C", "Fist", "L", "Ok", "Palm", "Peace", "None"]
"""A gesture's label (the messages' and the grammar files' type)."""
GESTURES: tuple[str, ...] = get_args(Gesture)
"""Every label the classifier can name, in the order of its outputs; "None" means no hand (or
nothing recognisable)."""
