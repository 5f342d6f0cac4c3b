"""Constructor options that moved or were removed, handled as SB3 does: a warning naming the new place for
one release (the option still works), or an error naming what to do instead."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Moved:
    """An option that now lives at ``key`` of the dict option ``into``, or is the option ``into`` itself
    (``key`` None: a rename).

    :param note: what the warning adds (e.g. the release that removes it)
    """

    into: str
    key: str | None = None
    note: str = ""

    def where(self) -> str:
        return f"{self.into}={{'{self.key}': ...}}" if self.key else f"{self.into}=..."


@dataclass(frozen=True)
class Removed:
    """An option with no replacement in the library: accepted (with a warning) only at ``neutral``, the value
    it behaved as by default; any other value is an error that says ``instead``."""

    neutral: Any
    instead: str


@dataclass(frozen=True)
class Deprecated:
    """An option that still works, for one release, and then goes: ``note`` says what to do meanwhile."""

    note: str


Change = Moved | Removed | Deprecated


def upgrade(owner: str, given: Mapping[str, Any], changes: Mapping[str, Change], options: dict[str, Any],
            saved: bool = False, stacklevel: int = 4) -> dict[str, Any]:
    """``options`` (name -> value; dict options as dicts or None) with every option of ``given`` that moved put
    in its new place.

    :param owner: the class, for the messages
    :param given: deprecated options and their values (from a constructor's ``**kwargs`` or a saved model)
    :param saved: they come from a model saved by an earlier release: no warning for what moved (it loads
        as it trained); a removed option away from its neutral value still fails, naming what to do
    :param stacklevel: the warnings' frame, counted from here (4: a subclass constructor's caller)
    :raises TypeError: an option that never existed (as Python says for an unknown keyword)
    :raises ValueError: a removed option at another value than its neutral one, or an option given in both places
    """
    unknown = sorted(set(given) - set(changes))
    if unknown:
        raise TypeError(f"{owner}() got an unexpected keyword argument {unknown[0]!r}")
    upgraded = {name: dict(value) if isinstance(value, Mapping) else value for name, value in options.items()}
    for name, value in given.items():
        change = changes[name]
        if isinstance(change, Removed):
            if value != change.neutral:
                source = "this model was saved with" if saved else f"{owner} no longer has"
                raise ValueError(f"{source} {name}={value!r}: {change.instead}")
            if not saved:
                warnings.warn(f"{owner}({name}=...) is deprecated and does nothing: {change.instead}",
                              FutureWarning, stacklevel=stacklevel)
            continue
        if isinstance(change, Deprecated):
            upgraded[name] = value
            if not saved:
                warnings.warn(f"{owner}({name}=...) is deprecated: {change.note}", FutureWarning,
                              stacklevel=stacklevel)
            continue
        if change.key is None:  # a rename: given under both names is given twice (None: not given)
            if upgraded.get(change.into) is not None and not saved:
                raise ValueError(f"{owner}: {name} and {change.into} both given: pass only {change.into}")
            upgraded[change.into] = value
        else:
            part = dict(upgraded.get(change.into) or {})
            if change.key in part and part[change.key] != value and not saved:
                raise ValueError(f"{owner}: {name} and {change.into}['{change.key}'] both given: pass only "
                                 f"{change.where()}")
            part.setdefault(change.key, value)
            upgraded[change.into] = part
        if not saved:
            warnings.warn(f"{owner}({name}=...) is deprecated: pass {change.where()} instead{change.note}",
                          FutureWarning, stacklevel=stacklevel)
    return upgraded


def check_keys(owner: str, option: str, given: Mapping[str, Any] | None, allowed: Mapping[str, Any],
               context: str = "") -> dict[str, Any]:
    """``given`` (a dict option) completed with the defaults of ``allowed`` (key -> default).

    :raises ValueError: naming the first key that ``allowed`` does not have, and the keys it has
    """
    given = dict(given or {})
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        keys = ", ".join(allowed) if allowed else "none"
        raise ValueError(f"{owner}: {option} has no key {unknown[0]!r}{context}; its keys: {keys}")
    return {**allowed, **given}


RENAMED_POLICY_KWARGS = {"feature_dim": "branch_dim"}
"""``policy_kwargs`` keys under their old names (old -> new), accepted for one release."""


def rename_policy_kwargs(owner: str, policy_kwargs: Mapping[str, Any] | None, warn: bool = True,
                         stacklevel: int = 4) -> dict[str, Any] | None:
    """``policy_kwargs`` with the keys of :data:`RENAMED_POLICY_KWARGS` under their new names.

    :param warn: a ``FutureWarning`` per old name (False for a model saved by an earlier release: it loads
        as it trained)
    :param stacklevel: the warning's frame, counted from here (4: a subclass constructor's caller)
    :raises ValueError: a key given under both names
    """
    if policy_kwargs is None:
        return None
    renamed = dict(policy_kwargs)
    for old, new in RENAMED_POLICY_KWARGS.items():
        if old not in renamed:
            continue
        if new in renamed:
            raise ValueError(f"{owner}: policy_kwargs has both {old!r} and {new!r}: pass only {new!r}")
        renamed[new] = renamed.pop(old)
        if warn:
            warnings.warn(f"{owner}: policy_kwargs['{old}'] is deprecated: pass policy_kwargs['{new}'] instead",
                          FutureWarning, stacklevel=stacklevel)
    return renamed
