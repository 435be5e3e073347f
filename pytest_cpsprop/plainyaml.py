"""YAML as the plugin reads and writes it: plain data, and no aliases.

Store files and space files are reviewed and committed by people, so they
hold plain mappings, lists and scalars. PyYAML's safe loader already refuses
Python objects; it still expands aliases, and a few hundred bytes of nested
aliases (a "billion laughs" document) expand to gigabytes and hang the run.
Nothing the plugin writes uses an alias, so reading one is refused at once,
with a message, and writing never makes one.
"""

from __future__ import annotations

from typing import Any


class AliasError(ValueError):
    """A YAML document uses an alias (``*name``), which the plugin never writes."""


def load(text: str) -> Any:
    """``text`` parsed as plain YAML; an alias raises :class:`AliasError`."""
    import yaml

    class NoAliases(yaml.SafeLoader):
        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                event = self.peek_event()
                raise AliasError(f"line {event.start_mark.line + 1}: an alias "
                                 f"(*{event.anchor}); plain YAML only, write the value out")
            return super().compose_node(parent, index)

    loader = NoAliases(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def dump(doc: Any) -> str:
    """``doc`` as block YAML, in the order given, never with an alias."""
    import yaml

    class NoAliases(yaml.SafeDumper):
        def ignore_aliases(self, data: Any) -> bool:
            return True

    return yaml.dump(doc, Dumper=NoAliases, sort_keys=False, default_flow_style=False,
                     width=1000)
