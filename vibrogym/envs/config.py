"""Frozen, validated configuration of each env (gymnax's ``EnvParams``, apart from state).

Each env's keyword arguments (``gymnasium.make(id, **kwargs)``) are one frozen dataclass, a
subclass of :class:`EnvConfig` defined next to its core in the env module, built by
:meth:`EnvConfig.from_kwargs` and checked field by field in ``__post_init__``: a field's
metadata declares its unit, its allowed range or values, and its meaning; the errors name
the field, the value and the allowed range, as everywhere in the package
(``control_rate_hz = 5 Hz is outside the allowed range [20, 20000] Hz``). Unknown keywords
raise :class:`~vibrogym.errors.OptionError` (a ``TypeError``).

Each core names its class (``core_class.config_class``) and keeps the instance as
``core.config``: :class:`~vibrogym.envs.inverted_l.InvertedLConfig`,
:class:`~vibrogym.envs.beam.ViscoelasticBeamConfig`,
:class:`~vibrogym.envs.amb.AMBSpindleConfig`.

Shared names: the same concept has the same field name in every env (``scenario``,
``control_rate_hz``, ``episode_length_s``, ``sensor_noise_std``, ``control_weight``,
``obs_window``, ``observation``, ``expose_state``); units follow each plant's signals and are
stated per field. The sensor noise was named per plant before; those keywords stay accepted
as documented aliases (:attr:`EnvConfig.ALIASES`): ``sensor_noise_v`` (inverted L, V),
``sensor_noise`` (beam, microstrain), ``sensor_noise_m`` (AMB, m). The per-reset scenario
option keeps the plant's own name (``options={"sensor_noise_v": ...}``).

Fields validated downstream (``kind="downstream"``) are passed on as given: ``scenario`` (the
core's scenario parser), ``observation`` (:class:`~vibrogym.envs.observation.ObservationMap`)
and ``dtype`` (:func:`~vibrogym.envs.stacked.check_dtype`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Self

from vibrogym.errors import (
    OptionError,
    ParameterError,
    check_bool,
    check_choice,
    check_int,
    check_keys,
    check_mapping,
    check_range,
)

__all__ = ["EnvConfig", "one_step", "param"]


def param(
    default, kind: str, doc: str, unit: str = "", low=None, high=None, choices=(), what: str = ""
) -> Any:
    """A field of an :class:`EnvConfig` subclass, its checks in the field's metadata.

    Parameters
    ----------
    default
        The default value.
    kind : str
        ``"number"`` / ``"integer"`` (``low <= value <= high``), ``"bool"``, ``"choice"``
        (one of ``choices``), ``"optional_integer"`` (None or an integer in range),
        ``"plant"`` (a dict of plant-parameter fields, ``choices`` the allowed keys) or
        ``"downstream"`` (passed on as given, checked where it is used).
    doc : str
        What the field means (one line).
    unit : str
        Its unit, shown in errors (``"Hz"``; empty: none).
    low, high : float or callable, optional
        The allowed range; a bound may be a function of the config for ranges that depend
        on an earlier field.
    choices : tuple
        Allowed values (``"choice"``) or keys (``"plant"``).
    what : str
        How errors describe a ``"plant"`` mapping (``"a dict of AMBParams fields"``).

    Returns
    -------
    dataclasses.Field
    """
    return field(
        default=default,
        metadata={
            "kind": kind,
            "doc": doc,
            "unit": unit,
            "low": low,
            "high": high,
            "choices": choices,
            "what": what,
        },
    )


def _bound(b, cfg):
    return b(cfg) if callable(b) else b


@dataclass(frozen=True)
class EnvConfig:
    """Base of the env configs: validation from the field metadata (see :func:`param`).

    Fields are checked in declaration order, so a bound may depend on an earlier field
    (``episode_length_s >= 1 / control_rate_hz``); each checked value is stored converted
    (``float`` / ``int`` / ``bool``, a copied dict), exactly as the cores used it.
    """

    #: The env's name in error messages (``"InvertedL-v1"``).
    ENV: ClassVar[str] = ""
    #: Accepted old keyword -> field name.
    ALIASES: ClassVar[dict[str, str]] = {}

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, self._checked(f, getattr(self, f.name)))

    def _checked(self, f, value):
        m = f.metadata
        kind, name, unit = m["kind"], f.name, m["unit"]
        low, high = _bound(m["low"], self), _bound(m["high"], self)
        if kind == "number":
            return check_range(name, value, low, high, unit)
        if kind == "integer" or (kind == "optional_integer" and value is not None):
            return check_int(name, value, low, high)
        if kind == "bool":
            return check_bool(name, value)
        if kind == "choice":
            return check_choice(name, value, m["choices"])
        if kind == "plant":
            kw = check_mapping(name, value, m["what"])
            check_keys(name, kw, m["choices"])
            return kw  # a copy (a mappingproxy would not pickle)
        return value  # optional_integer None, downstream

    @classmethod
    def from_kwargs(cls, **kwargs) -> Self:
        """The config of ``gymnasium.make(id, **kwargs)``.

        Parameters
        ----------
        **kwargs
            The env's keyword arguments (fields or :attr:`ALIASES`; missing ones take the
            field's default).

        Returns
        -------
        EnvConfig
            The frozen, validated config (an instance of ``cls``).

        Raises
        ------
        OptionError
            An unknown keyword (the message lists the allowed ones), or a field given both
            by its name and by an alias.
        ParameterError
            A value outside its field's range (named by the keyword the caller used).
        """
        names = {f.name for f in fields(cls)}
        check_keys(cls.ENV, kwargs, names | set(cls.ALIASES))
        used = {old: new for old, new in cls.ALIASES.items() if old in kwargs}
        both = [f"{old!r} and {new!r}" for old, new in used.items() if new in kwargs]
        if both:
            raise OptionError(f"{cls.ENV}: {', '.join(both)} name the same field; give one")
        kw = {used.get(k, k): v for k, v in kwargs.items()}
        try:
            return cls(**kw)
        except ParameterError as exc:  # name the keyword the caller wrote
            msg = str(exc)
            for old, new in used.items():
                if msg.startswith(new + " "):
                    raise type(exc)(old + msg[len(new) :]) from None
            raise


def one_step(cfg) -> float:
    """The lower bound of ``episode_length_s``: one control period, ``1 / control_rate_hz`` (s).

    Parameters
    ----------
    cfg : EnvConfig
        A config whose ``control_rate_hz`` is already checked.

    Returns
    -------
    float
    """
    return 1.0 / cfg.control_rate_hz
