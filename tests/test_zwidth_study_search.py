"""``hule-viz study``'s [search] table takes the search's settings: resolution, coarse to fine,
the energy the passivity verdict judges."""

from __future__ import annotations

import pytest

from hule_viz.analysis.zwidth.study import _search
from hule_viz.errors import ParamError


def test_the_search_table_takes_coarse_and_energy() -> None:
    s, checks = _search({"rel_tol": 0.05, "coarse": 0.1, "energy": "measured", "checks": 2})
    assert (s.rel_tol, s.coarse, s.energy, checks) == (0.05, 0.1, "measured", 2)


@pytest.mark.parametrize(
    ("raw", "name"),
    [({"energy": "heat"}, "search.energy"), ({"coarse": 0.01}, "search.coarse"),
     ({"coarse": "x"}, "search.coarse"), ({"resolution": 0.1}, "search.resolution")],
)  # fmt: skip
def test_bad_search_settings_are_named(raw: dict, name: str) -> None:
    with pytest.raises(ParamError) as exc:
        _search(raw)
    assert exc.value.name == name
