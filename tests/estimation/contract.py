"""What ``Estimate.to_dict()`` (and ``phri estimate --json``) promises, for both test folders."""

from __future__ import annotations

#: Keys every estimate JSON document carries.
ESTIMATE_JSON_KEYS = frozenset(
    {
        "method",
        "theta",
        "theta_std",
        "mass_kg",
        "com_m",
        "inertia_kg_m2",
        "inertia_com_kg_m2",
        "physically_consistent",
        "offsets",
        "clock_offset_s",
        "excitation",
        "residual_rms",
        "samples",
        "duration_s",
    }
)
