"""``bending-stiffness`` (docs/model.md §5): EI itself (N m^2/rib) added to the pure-string model,
turning it into equation (11). Its JSON name is plain ``EI``."""

PARAM = "EI"
