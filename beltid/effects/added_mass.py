"""``added-mass`` (docs/model.md §5): a point mass m_p (kg) on the span at x_p (m from the left pulley's
tangent point), e.g. the shaker's mounting plate and force-transducer base. Applied as
m_p N(x_p)^T N(x_p) in the span FE mass matrix and as a point mass in the ANCF drive."""


def point_masses(values: dict, default_position_m: float):
    """[(mass_kg, position_m)] for the span models from effect parameter values."""
    m = values.get("added-mass.mass_kg", 0.0)
    x = values.get("added-mass.position_m", default_position_m)
    return [(m, x)] if m else []
