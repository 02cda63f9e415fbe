"""Read-only JSON values: a tree's provenance, which its content hash covers.

A :class:`~xain_verify.model.TreePolicy` is immutable (its node arrays are
read-only), so its content hash is computed once. Its provenance is part of
that hash, so it is read-only too: :func:`freeze` copies a JSON value into
``dict``/``list`` subclasses whose mutators raise :class:`TypeError` (naming
the fix, ``tree.replace(provenance=...)``), so an in-place edit cannot leave a
stale cached hash behind. Reading them is reading a ``dict``/``list``:
``isinstance``, ``json.dumps``, ``{**p}``, ``[*p]`` all work; a shallow copy
(``copy.copy``, ``dict(p)``) is a plain top level over frozen values and
:func:`thaw` a plain deep copy, while ``copy.deepcopy`` and pickling keep
them frozen (a deep-copied tree stays immutable).
"""

from __future__ import annotations

__all__ = ["FrozenDict", "FrozenList", "freeze", "thaw"]

_FIX = "tree provenance is read-only (the content hash covers it): use tree.replace(provenance=...)"


def _refuse(self, *args, **kwargs):
    raise TypeError(_FIX)


class FrozenDict(dict):
    """A ``dict`` that refuses every change."""

    __slots__ = ()
    __setitem__ = __delitem__ = __ior__ = _refuse
    clear = pop = popitem = setdefault = update = _refuse

    def __copy__(self):
        return dict(self)

    def __deepcopy__(self, memo):
        return freeze(thaw(self))

    def __reduce__(self):
        return (freeze, (thaw(self),))


class FrozenList(list):
    """A ``list`` that refuses every change."""

    __slots__ = ()
    __setitem__ = __delitem__ = __iadd__ = __imul__ = _refuse
    append = clear = extend = insert = pop = remove = reverse = sort = _refuse

    def __copy__(self):
        return list(self)

    def __deepcopy__(self, memo):
        return freeze(thaw(self))

    def __reduce__(self):
        return (freeze, (thaw(self),))


def freeze(value):
    """A read-only deep copy of a JSON value (dicts and lists frozen; tuples read as lists)."""
    if isinstance(value, dict):
        return _frozen_dict(value)
    if isinstance(value, (list, tuple)):
        return _frozen_list(value)
    return value


def _frozen_dict(value: dict) -> FrozenDict:
    out = FrozenDict()
    for k, v in value.items():
        dict.__setitem__(out, k, freeze(v))
    return out


def _frozen_list(value) -> FrozenList:
    out = FrozenList()
    list.extend(out, (freeze(v) for v in value))
    return out


def thaw(value):
    """A plain, mutable deep copy of a (frozen) JSON value."""
    if isinstance(value, dict):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, list):
        return [thaw(v) for v in value]
    return value
