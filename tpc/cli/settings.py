"""``tpc settings``: every solver setting with its default, range and unit; a preset's values."""

from __future__ import annotations


def cmd_settings(args) -> int:
    from tpc.model.settings import PRESETS, preset, table_text, toml_text, toml_value

    if args.preset == "list":
        print("\n".join(PRESETS))
    elif args.preset is not None:
        values = preset(args.preset)
        print("\n".join(f"{k} = {toml_value(v)}" for k, v in values.items()) if values
              else f"# preset {args.preset}: every setting at its default")
    else:
        print(toml_text() if args.toml else table_text(), end="" if args.toml else "\n")
    return 0
