"""A job's stream, typed: one dataclass per event kind of ``GET /v1/jobs/{id}/events``."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Union


@dataclass(frozen=True)
class Progress:
    id: int
    t: float
    t_star: Optional[float]
    events: int
    events_per_second: float
    fraction: float
    wall_seconds: float
    eta_seconds: Optional[float]


@dataclass(frozen=True)
class Stress:
    """Wall stress bins completed since the last batch: rows of (t*, P* top, P* bottom)."""

    id: int
    columns: List[str]
    rows: List[List[float]]

    def frame(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns)


@dataclass(frozen=True)
class Q6:
    id: int
    t_star: float
    q6: Optional[float]
    bonds: int
    random_reference: Optional[float]
    solid_like: Optional[float]


@dataclass(frozen=True)
class Profile:
    """The layer profiles of one sampling time: one row per layer, from the bottom plate."""

    id: int
    t_star: float
    columns: List[str]
    rows: List[List[Optional[float]]]

    def column(self, name: str) -> List[Optional[float]]:
        k = self.columns.index(name)
        return [r[k] for r in self.rows]

    def frame(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns)


@dataclass(frozen=True)
class Positions:
    """A decimated snapshot for the Y-Z projection: every ``every``-th sphere's
    Y* = y/Lx, Z* (from mid-gap, over Lx), V*x and whether it is solid-like."""

    id: int
    t_star: float
    every: int
    y_star: List[float]
    z_star: List[float]
    vx_star: List[float]
    solid_like: List[bool]


@dataclass(frozen=True)
class Status:
    id: int
    status: str
    error: Optional[Dict[str, Any]] = None
    reason: Optional[str] = None


@dataclass(frozen=True)
class Done:
    id: int


@dataclass(frozen=True)
class Unknown:
    """An event kind this client does not know (a newer server's): kept, not dropped."""

    id: int
    kind: str
    data: Dict[str, Any] = field(default_factory=dict)


Event = Union[Progress, Stress, Q6, Profile, Positions, Status, Done, Unknown]

_KINDS = {
    "progress": Progress,
    "stress": Stress,
    "q6": Q6,
    "profile": Profile,
    "positions": Positions,
    "status": Status,
}


def decode(seq: int, kind: str, data: str) -> Event:
    """One SSE event (its id, event name and data) as its dataclass."""
    body = json.loads(data) if data else {}
    if kind == "done":
        return Done(seq)
    cls = _KINDS.get(kind)
    if cls is None:
        return Unknown(seq, kind, body)
    names = cls.__dataclass_fields__.keys() - {"id"}
    return cls(id=seq, **{k: body.get(k) for k in names})
