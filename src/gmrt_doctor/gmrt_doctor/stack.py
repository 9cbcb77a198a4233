"""Several effects at once: a model with effects already found, and one more (or all) free.

:class:`Joint` presents a list of candidate forms as one candidate: the
parameters of the *free* members (renamed ``<i>.<name>``) are fitted, the
others stay at their values. ``apply`` applies the members in order,
``measure`` composes what the DAQ reads, ``inputs`` adds their replay inputs.
Forward selection fits ``Joint([found..., new], free=[False..., True])`` on
top of the effects found so far; the joint refit frees them all.
"""
from __future__ import annotations

import dataclasses

from gmrt_common.axis_params import AxisParams

from .effects import Candidate, Param
from .recording import Recording

__all__ = ['Joint', 'split_values']


def _pre(i: int, name: str) -> str:
    return f'{i}.{name}'


def split_values(values: dict, n: int) -> list[dict]:
    """Joint values {'<i>.<name>': v} -> per-member {name: v}."""
    out = [dict() for _ in range(n)]
    for k, v in values.items():
        i, name = k.split('.', 1)
        out[int(i)][name] = v
    return out


class Joint(Candidate):
    """Members applied in order; the free ones' parameters fitted."""

    def __init__(self, members: list[Candidate], values: list[dict], free: list[bool], rec: Recording | None = None):
        self.members = list(members)
        self.base_values = [dict(v) for v in values]
        self.free = list(free)
        last = [m for m, f in zip(members, free) if f]
        params = []
        self._member_params = []
        for i, (m, f) in enumerate(zip(members, free)):
            mp = m.params_for(rec) if rec is not None else m.params
            self._member_params.append(mp)
            if f:
                params += [dataclasses.replace(q, name=_pre(i, q.name)) for q in mp]
        one = last[0] if len(last) == 1 else None
        super().__init__(
            family='+'.join(m.family for m in members), form='+'.join(m.form for m in members),
            acts_at='; '.join(m.acts_at for m in members), doc=' and '.join(m.doc for m in members),
            excites=' / '.join(m.excites for m in members), params=tuple(params),
            method=one.method if one is not None else 'ls')
        if one is not None:
            self.beam = getattr(one, 'beam', 1)
            pz = getattr(one, 'prezoom', None)
            if pz:
                self.prezoom = _pre(members.index(one), pz)
        self.measurement_only = all(m.measurement_only for m, f in zip(members, free) if f)

    # -- values ---------------------------------------------------------
    def _split(self, p: AxisParams, values: dict) -> list[dict]:
        per = [dict(v) for v in self.base_values]
        for i, v in enumerate(split_values({k: x for k, x in values.items() if '.' in k}, len(self.members))):
            per[i].update(v)
        return per

    def params_for(self, rec):
        return self.params

    def nominal(self, p):
        out = {}
        for i, (m, f, v) in enumerate(zip(self.members, self.free, self.base_values)):
            if f:
                src = v if v else m.nominal(p)
                out.update({_pre(i, q.name): src.get(q.name, m.nominal(p).get(q.name))
                            for q in self._member_params[i]})
        return out

    def grid(self, p):
        pts = []
        for i, (m, f) in enumerate(zip(self.members, self.free)):
            if not f:
                continue
            for g in m.grid(p):
                pt = self.nominal(p)
                pt.update({_pre(i, k): x for k, x in g.items()})
                pts.append(pt)
        return pts

    # -- physics --------------------------------------------------------
    def apply(self, p, values):
        q = p
        for m, v in zip(self.members, self._split(p, values)):
            q = m.apply(q, v)
        return q

    def inputs(self, p, values):
        out: dict = {}
        q = p
        for m, v in zip(self.members, self._split(p, values)):
            for k, x in m.inputs(q, v).items():
                out[k] = out.get(k, 0.0) + x
            q = m.apply(q, v)
        return out

    def measure(self, analog, values):
        for m, v in zip(self.members, self._split(None, values)):
            analog = m.measure(analog, v)
        return analog

    # -- reporting ------------------------------------------------------
    def member_values(self, values: dict) -> list[dict]:
        return self._split(None, values)

    def report(self, p, values):
        out = {}
        q = p
        for i, (m, v) in enumerate(zip(self.members, self._split(p, values))):
            out.update({_pre(i, k): x for k, x in m.report(q, v).items()})
            q = m.apply(q, v)
        return out

    def report_run(self, p, values, pred):
        out = {}
        q = p
        for i, (m, v) in enumerate(zip(self.members, self._split(p, values))):
            out.update({_pre(i, k): x for k, x in m.report_run(q, v, pred).items()})
            q = m.apply(q, v)
        return out

    def units(self):
        out = {}
        for i, m in enumerate(self.members):
            out.update({_pre(i, k): u for k, u in m.units().items()})
        return out

    def primary(self, p, values):
        out = []
        q = p
        for i, (m, v, f) in enumerate(zip(self.members, self._split(p, values), self.free)):
            if f:
                out += [_pre(i, k) for k in m.primary(q, v)]
            q = m.apply(q, v)
        return out

    def material(self, p, values):
        q = p
        for m, v, f in zip(self.members, self._split(p, values), self.free):
            if f:
                why = m.material(q, v)
                if why:
                    return f'{m.family}: {why}'
            q = m.apply(q, v)
        return None

    def plausible(self, p, values):
        q = p
        for m, v, f in zip(self.members, self._split(p, values), self.free):
            why = m.plausible(q, v)
            if why:
                return f'{m.family}: {why}'
            q = m.apply(q, v)
        return None

    def magnitude(self, p, values):
        q = p
        for m, v, f in zip(self.members, self._split(p, values), self.free):
            if f:
                return m.magnitude(q, v)
            q = m.apply(q, v)
        return 0.0

    def changes(self, pc, pf, values):
        out = {}
        for m, v in zip(self.members, self._split(pc, values)):
            out.update(m.changes(pc, pf, v))
        return out
