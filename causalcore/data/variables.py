"""Named state variables over a vector observation: what one bit of a causal graph stands for.

``"pos=0,vel=1,light=2"`` names three variables of one dimension each;
``"joints=0-2,light=3"`` (a range) or ``"wheels=4+6"`` (a list) makes one
variable of several dimensions, so that one graph bit masks them together.
Dimensions the spec leaves out are variables of their own, named ``x<d>``,
after the named ones. Without a spec every dimension is a variable ``x<d>``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Variables:
    """The state variables: their names and, for each, the observation dimensions it covers."""

    names: tuple[str, ...]
    dims: tuple[tuple[int, ...], ...]

    @property
    def n_dims(self) -> int:
        return sum(len(d) for d in self.dims)

    def groups(self) -> tuple[int, ...]:
        """For each observation dimension, the index of its variable (the MLP's ``groups``)."""
        out = [0] * self.n_dims
        for v, dims in enumerate(self.dims):
            for d in dims:
                out[d] = v
        return tuple(out)

    def identity(self) -> bool:
        """Every dimension its own variable, in order (the graph is a mask over dimensions)."""
        return all(d == (i,) for i, d in enumerate(self.dims))

    def unnamed(self) -> bool:
        """The variables no spec names: one per dimension, ``x0``, ``x1``, ... (``--variables`` can be left out)."""
        return self.identity() and self.names == tuple(f"x{d}" for d in range(self.n_dims))

    def index(self, token: str) -> int:
        """A variable by name or by index (the user's ``--suspect`` entries)."""
        token = token.strip()
        if token in self.names:
            return self.names.index(token)
        try:
            i = int(token)
        except ValueError:
            raise ValueError(f"unknown variable {token!r}; the variables are {', '.join(self.names)}") from None
        if not 0 <= i < len(self.names):
            raise ValueError(f"suspect index {i} is out of range: the state has {len(self.names)} variables (0..{len(self.names) - 1}: {', '.join(self.names)})")
        return i

    def suspects(self, text: str | list[str]) -> tuple[int, ...]:
        """The suspected variables (comma-separated names or indices), sorted, each once; never all of them."""
        tokens = [t for t in (text.split(",") if isinstance(text, str) else text) if str(t).strip()]
        if not tokens:
            raise ValueError("--suspect needs at least one variable (a name or an index)")
        found = tuple(sorted({self.index(str(t)) for t in tokens}))
        if len(found) == len(self.names):
            raise ValueError("every variable is a suspect: the original setting would see nothing; leave at least one out")
        return found

    def kept_dims(self, dropped: tuple[int, ...]) -> tuple[int, ...]:
        """The observation dimensions of every variable not in ``dropped``, in dimension order."""
        return tuple(sorted(d for v, dims in enumerate(self.dims) if v not in dropped for d in dims))

    def kept_names(self, graph) -> list[str]:
        """The names of the variables a graph keeps (its bits that are 1)."""
        return [n for n, bit in zip(self.names, graph, strict=True) if int(bit)]

    def spec(self) -> str:
        """The spec that builds these variables again (``parse_variables(v.spec(), n) == v``)."""
        return ",".join(f"{n}={'+'.join(map(str, d))}" for n, d in zip(self.names, self.dims, strict=True))


def parse_variables(text: str | None, n_dims: int) -> Variables:
    """Variables over an ``n_dims``-dimensional observation from a spec (module docstring); None: one per dimension."""
    if n_dims <= 0:
        raise ValueError(f"the observation must have at least one dimension, got {n_dims}")
    names: list[str] = []
    dims: list[tuple[int, ...]] = []
    owner: dict[int, str] = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        name, sep, where = part.partition("=")
        name = name.strip()
        if not sep or not _NAME.match(name):
            raise ValueError(f"--variables: {part.strip()!r} is not NAME=DIMS (e.g. pos=0, joints=0-2, wheels=4+6)")
        if name in names:
            raise ValueError(f"--variables: {name!r} is named twice")
        covered = _dims(where.strip(), name, n_dims)
        for d in covered:
            if d in owner:
                raise ValueError(f"--variables: dimension {d} is in both {owner[d]!r} and {name!r} (groups must not overlap)")
            owner[d] = name
        names.append(name)
        dims.append(covered)
    for d in range(n_dims):
        if d not in owner:
            names.append(f"x{d}")
            dims.append((d,))
    if len(set(names)) != len(names):
        raise ValueError(f"--variables: a name clashes with an unnamed dimension's default name x<d>: {', '.join(names)}")
    return Variables(tuple(names), tuple(dims))


def _dims(text: str, name: str, n_dims: int) -> tuple[int, ...]:
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-"))
            found = list(range(lo, hi + 1)) if lo <= hi else []
        else:
            found = [int(x) for x in text.split("+")]
    except ValueError:
        raise ValueError(f"--variables: {name}={text!r}: dimensions are an index, a range i-j or a list i+j+k") from None
    if not found:
        raise ValueError(f"--variables: {name}={text!r} covers no dimension")
    bad = [d for d in found if not 0 <= d < n_dims]
    if bad:
        raise ValueError(f"--variables: {name} names dimension {bad[0]}, but the observation has {n_dims} (0..{n_dims - 1})")
    if len(set(found)) != len(found):
        raise ValueError(f"--variables: {name}={text!r} names a dimension twice")
    return tuple(found)


def variables_from_spec(spec: str) -> Variables:
    """The variables a stored ``Variables.spec()`` describes (it names every dimension)."""
    n_dims = sum(len(dims.split("+")) for dims in (part.partition("=")[2] for part in spec.split(",")))
    return parse_variables(spec, n_dims)


def columns(x: np.ndarray, dims) -> np.ndarray:
    """``x[:, dims]`` in C order: numpy may lay a column selection out in Fortran order, and torch's
    matrix products then sum in another order (the last bits differ from BC on those columns alone)."""
    return np.ascontiguousarray(np.asarray(x)[:, list(dims)])
