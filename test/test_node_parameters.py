"""docs/parameters.md is what the nodes declare, and each described dataclass field reaches its node."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.graph
def test_docs_parameters_md_is_generated_from_the_nodes_declarations():
    from shake_table_launch.parameters_doc import render
    page = render()
    current = (ROOT / 'docs' / 'parameters.md').read_text()
    assert current == page, ('docs/parameters.md is out of date: regenerate it with '
                             'python -m shake_table_launch.parameters_doc > docs/parameters.md')


@pytest.mark.unit
@pytest.mark.parametrize('cls_path', [
    'table_plant.models.TableParameters', 'numerical_structure.sdof.StructureParameters',
    'numerical_structure.springs.TrilinearParameters', 'nsbc_controller.linear_model.PhysicalModel',
    'nsbc_controller.settings.ControllerSettings', 'table_plant.safety.SafetySettings',
], ids=lambda p: p.rsplit('.', 1)[1])
def test_a_described_default_lies_in_its_own_range(cls_path):
    import importlib

    from shake_table_graph.schema import described_fields
    module, name = cls_path.rsplit('.', 1)
    cls = getattr(importlib.import_module(module), name)
    fields = described_fields(cls)
    assert fields
    for field, default, info in fields:
        if info.low is not None:
            assert info.low <= default <= info.high, f'{name}.{field} = {default} outside [{info.low}, {info.high}]'
        if info.choices is not None:
            assert default in info.choices, f'{name}.{field} = {default!r} not one of {info.choices}'
        assert info.description and info.unit is not None
