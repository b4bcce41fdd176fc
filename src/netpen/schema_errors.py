"""The one-line message of a schema error, shared by the scenario loader and the operator's commands.

A pydantic error names its field as a path and its problem in pydantic's words;
:func:`format_error` turns it into ``scenario.toml: guidance.distance_m: Input should be
greater than 0 (got -1.0)``. :mod:`netpen.scenario` words a bad file with it and
:mod:`netpen.operator_input` a bad command, so both read alike. It imports nothing from netpen:
the schema checks its ``[[operator]]`` schedule through :mod:`netpen.operator_input`, which
therefore cannot import the schema.
"""

from __future__ import annotations

__all__ = ["format_error"]


def format_error(err: dict, source: str) -> str:
    """One line for one pydantic error: where it came from, the dotted field and what is wrong.

    Parameters
    ----------
    err : dict
        One entry of :meth:`pydantic.ValidationError.errors`.
    source : str
        Where the data came from (a file name), the line's first part.

    Returns
    -------
    str
        ``"<source>: <field>: <message> (got <value>)"``; the value is left out for a missing
        or unknown key and for a whole table.
    """
    loc = [str(p) for p in err["loc"]]
    # a discriminated union puts its tag in the path ("net.cage.moorings"): drop it
    if len(loc) >= 2 and loc[0] == "net" and loc[1] in ("wall", "basin", "cage", "mesh"):
        del loc[1]
    field = ".".join(loc)
    typ = err["type"]
    got = err.get("input")
    msg = err["msg"]
    if typ == "extra_forbidden":
        msg = "unknown key"
    elif typ == "value_error":
        msg = msg.removeprefix("Value error, ")
        if ": " in msg:  # our validators name the field themselves
            sub, msg = msg.split(": ", 1)
            field = f"{field}.{sub}" if field else sub
    elif typ == "finite_number":
        msg = "must be a finite number"
    elif typ == "union_tag_invalid":
        field, msg = "net.kind", "must be one of 'wall', 'basin', 'cage', 'mesh'"
    elif typ == "missing":
        msg = "required key is missing"
    detail = "" if typ in ("missing", "extra_forbidden") or isinstance(got, dict) else f" (got {got!r})"
    return f"{source}: {field}: {msg}{detail}"
