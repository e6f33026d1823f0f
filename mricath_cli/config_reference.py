"""Moved to :mod:`mricath_cli.config.reference`; this module keeps the old import path and
``python -m mricath_cli.config_reference > docs/config-reference.md`` working."""

from .config.reference import (  # noqa: F401
    EXAMPLES, KINDS, FieldRow, _REFERENCED, _cell, _constraints, _default, _doc, _members, field_rows,
    reference_markdown, schema_json, show_text, type_name, unit_of)

if __name__ == "__main__":  # pragma: no cover
    print(reference_markdown(), end="")
