"""The documentation builds, and its reference pages match the code.

* ``mkdocs build --strict`` succeeds (broken links, missing pages and stray
  files fail it);
* ``docs/options.md`` documents every option of ``pytest_cpsprop.options``
  with its ini key, and names no ``--cps-`` option that does not exist;
* ``docs/reports.md`` documents every field of the JSON report's schema.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

from pytest_cpsprop.options import OPTIONS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_mkdocs_build_is_strict_clean(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
         str(tmp_path / "site"), "--config-file", str(ROOT / "mkdocs.yml")],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "site" / "index.html").is_file()


def test_links_and_anchors_resolve(tmp_path: Path) -> None:
    """The same build with anchor validation, which mkdocs has from 1.6 on."""
    import mkdocs
    import yaml

    if tuple(int(x) for x in mkdocs.__version__.split(".")[:2]) < (1, 6):
        pytest.skip("anchor validation needs mkdocs >= 1.6")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    config["docs_dir"] = str(DOCS)
    config["validation"] = {"anchors": "warn", "unrecognized_links": "warn"}
    path = tmp_path / "mkdocs.yml"
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
         str(tmp_path / "site"), "--config-file", str(path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr


def _options_page() -> str:
    return (DOCS / "options.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("opt", OPTIONS, ids=[o.name for o in OPTIONS])
def test_every_option_has_a_table_row_with_its_ini_key(opt) -> None:
    flag = f"`--{opt.name}"
    rows = [line for line in _options_page().splitlines()
            if line.startswith("|") and flag in line.split("|")[1]]
    assert rows, f"docs/options.md has no table row for --{opt.name}"
    assert any(f"`{opt.ini}`" in row for row in rows), \
        f"the row of --{opt.name} in docs/options.md does not name its ini key {opt.ini}"


def test_options_page_names_no_unknown_option() -> None:
    known = {o.name for o in OPTIONS}
    named = set(re.findall(r"--(cps-[a-z0-9]+(?:-[a-z0-9]+)*)", _options_page()))
    assert named, "docs/options.md names no option at all"
    assert named <= known, f"docs/options.md names unknown options: {sorted(named - known)}"
    ini_named = set(re.findall(r"\bcps_[a-z0-9_]+\b", _options_page())) - {"cps_result"}
    assert ini_named <= {o.ini for o in OPTIONS}, \
        f"docs/options.md names unknown ini keys: {sorted(ini_named - {o.ini for o in OPTIONS})}"


def _schema() -> dict:
    text = resources.files("pytest_cpsprop").joinpath("report_schema.json").read_text()
    return json.loads(text)


def _documented(field: str, page: str) -> bool:
    return f"`{field}`" in page


def test_reports_page_documents_every_field_of_a_test() -> None:
    page = (DOCS / "reports.md").read_text(encoding="utf-8")
    fields = _schema()["$defs"]["test"]["properties"]
    missing = [f for f in fields if not _documented(f, page)]
    assert not missing, f"docs/reports.md does not document test fields {missing}"


def _fields(node: dict, schema: dict) -> list[str]:
    """Names of the properties of a subschema, through $ref, oneOf and array items."""
    if "$ref" in node:
        node = schema["$defs"][node["$ref"].rsplit("/", 1)[-1]]
    names = list(node.get("properties", {}))
    for alternative in node.get("oneOf", []) + node.get("anyOf", []):
        names += _fields(alternative, schema)
    if isinstance(node.get("items"), dict):
        names += _fields(node["items"], schema)
    return names


def test_reports_page_documents_the_top_level_and_nested_objects() -> None:
    schema = _schema()
    page = (DOCS / "reports.md").read_text(encoding="utf-8")
    missing = [f for f in schema["properties"] if not _documented(f, page)]
    for name, sub in schema["$defs"]["test"]["properties"].items():
        missing += [f"{name}.{f}" for f in _fields(sub, schema)
                    if not _documented(f, page)]
    assert not missing, f"docs/reports.md does not document {missing}"
    version = schema["properties"]["schema_version"]["const"]
    assert f"`{version}`" in page, "docs/reports.md does not give the schema version"


def test_readme_options_table_lists_every_option_and_no_other():
    import re
    from pathlib import Path

    from pytest_cpsprop.options import OPTIONS

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    named = set(re.findall(r"^\| `--(cps-[a-z-]+)", readme, flags=re.M))
    assert named == {o.name for o in OPTIONS}
