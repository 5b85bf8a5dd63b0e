"""The hand's parameters and design files, the disc robots of Section III, and the
paper's closed-form conditions (docs/geometry.md sections 4, 8 and 9)."""
