"""MkDocs hook of the site (mkdocs.yml ``hooks``): the pages of ``extra.optional_nav`` join the
nav, in their section, when their file exists in ``docs/``; the others are left out, so the site
builds (strict) whichever of them have been written."""
from __future__ import annotations

from pathlib import Path


def on_config(config):
    docs = Path(config["docs_dir"])
    nav = config["nav"]
    listed = {str(v) for item in _walk(nav) for v in item.values() if isinstance(v, str)}
    for entry in config["extra"].get("optional_nav", []):
        f = entry["file"]
        if f in listed or not (docs / f).is_file():
            continue
        section = next((item for item in nav if isinstance(item, dict) and entry["section"] in item), None)
        if section is None:
            nav.append({entry["section"]: [{entry["title"]: f}]})
        else:
            section[entry["section"]].append({entry["title"]: f})
        listed.add(f)
    return config


def _walk(nav):
    for item in nav:
        if isinstance(item, dict):
            for v in item.values():
                if isinstance(v, list):
                    yield from _walk(v)
                else:
                    yield item
