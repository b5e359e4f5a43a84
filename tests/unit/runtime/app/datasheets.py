"""Reading the input table of a block's derived reference (`servolink blocks TYPE`,
docs/blocks.md), for the tests that check it against the declarations."""
from servolink.runtime.api.errors import GraphError
from servolink.runtime.app.reference import block_reference


def reference_inputs(cls):
    """The input table of the derived reference (`servolink blocks TYPE`, docs/blocks.md):
    {port: (the name cell, the feedthrough cell)}."""
    rows, table = {}, None
    for line in block_reference(cls).splitlines():
        if line.startswith("| ") and not line.startswith("| `"):
            table = line.split("|")[1].strip()
        elif table == "input" and line.startswith("| `"):
            name_cell, _kind, feedthrough = (c.strip() for c in line.split("|")[1:4])
            rows[name_cell.split("`")[1]] = name_cell, feedthrough
    return rows


def check_reference(cls):
    """The reference states the declared sample time rule, and each input's feedthrough
    (the In flag, or that it depends on parameters when the class computes it) and, for an
    optional input, the value it reads unconnected."""
    text = block_reference(cls)
    assert f"Default sample time: `{cls.sample_time}`." in text
    try:
        ports = cls("example", {}).input_ports()
    except GraphError:  # required parameters: the reference shows the declaration
        ports = cls.inputs
    rows = reference_inputs(cls)
    assert list(rows) == [p.name for p in ports]
    for p in ports:
        name_cell, feedthrough = rows[p.name]
        if cls.overrides("feedthrough"):
            assert feedthrough.startswith("depends on parameters"), (cls.type_name, p.name)
        else:
            assert feedthrough == ("yes" if p.feedthrough else "no"), (cls.type_name, p.name)
        assert ("(optional, default " in name_cell) == p.optional, (cls.type_name, p.name)
    assert cls.doc().strip(), f"{cls.type_name} has no docstring"
