"""``end-restraint`` (docs/model.md §5): rotational springs k_theta (N m/rad, whole belt, both ends
equal) at the span ends, standing in for the belt's wrap on the pulleys in the span models.
Applied inside :class:`beltid.models.beam_fe.SpanBeam` (a spring on each end rotation dof)."""

PARAM = "end-restraint.k_theta_Nm_per_rad"
