"""The collision rules and their spellings, defined once for the package (the engine's parser in
``crates/mpcflow-core/src/params.rs`` accepts exactly these): MPC-AT+a conserves the angular
momentum of every cell (Noguchi & Gompper 2008; the paper's choice), MPC-AT−a does not."""

from .errors import ParameterError

RULES = ("at+a", "at-a")


def check_rule(rule, name: str = "rule", what: str = "parameter") -> str:
    """The collision rule, lower-cased: one of RULES; the one check of it in the Python package
    (the engine's parser takes what this gives)."""
    if not isinstance(rule, str) or rule.lower() not in RULES:
        raise ParameterError(f"invalid {what} {name} = {rule!r}: one of {', '.join(repr(r) for r in RULES)}")
    return rule.lower()
