import numpy as np
import pytest

import tensfem as tf

X = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
C = np.array([[0, 1], [1, 2]])


def make(**kw):
    args = dict(nodes=X, members=C, kind=["bar", "cable"], axial_stiffness=[1.0, 2.0])
    args.update(kw)
    return tf.Structure(**args)


def test_defaults_zero_prestress():
    s = make()
    assert np.allclose(s.rest_length, [1.0, 1.0])
    assert s.dim == 2 and s.n_nodes == 3 and s.n_members == 2
    assert list(s.kind) == [tf.MemberKind.BAR, tf.MemberKind.CABLE]
    assert np.allclose(s.stiffness, [1.0, 2.0])


def test_frozen():
    s = make()
    with pytest.raises(AttributeError):
        s.nodes = X  # type: ignore[misc]
    with pytest.raises(ValueError):
        s.nodes[0, 0] = 3.0


def test_rest_length_from_prestrain_and_prestress():
    s = make(prestrain=[0.0, 0.01])
    assert s.rest_length[1] == pytest.approx(1 / 1.01)
    s2 = make(prestress=[0.0, 0.5])
    t = s2.stiffness * (s2.lengths() - s2.rest_length)
    assert t == pytest.approx([0.0, 0.5])
    s3 = make(axial_stiffness=None, stiffness=[5.0, 7.0], rest_length=[0.5, 0.9])
    assert s3.stiffness == pytest.approx([5.0, 7.0])
    assert s3.axial_stiffness == pytest.approx([2.5, 6.3])


def test_kinds_accept_enum_and_scalar():
    assert list(make(kind=[tf.MemberKind.CABLE, "Bar"]).kind) == [1, 0]
    assert list(make(kind="cable").kind) == [1, 1]


@pytest.mark.parametrize(
    "kw, pattern",
    [
        (dict(nodes=np.zeros((3, 4))), r"Structure.nodes: expected shape \(n_nodes, dim\) with dim 1, 2 or 3"),
        (dict(nodes=[[0, 0], [1, np.nan], [1, 1]]), r"Structure.nodes\[1, 1\]: non-finite value nan"),
        (dict(nodes="abc"), r"Structure.nodes"),
        # numpy reads "1.5" as 1.5 and True as 1: a scene's typo would pass as a number
        (dict(nodes=[[0, 0], ["1", 0], [1, 1]]), r"Structure.nodes\[1, 0\]: must hold coordinates.*got '1'"),
        (dict(nodes=[[0, 0], [1, 0], [1, True]]), r"Structure.nodes\[2, 1\]: must hold coordinates.*got True"),
        (dict(members=[[0, 1], [True, 2]]), r"Structure.members\[1, 0\]: must hold node indices.*got True"),
        (dict(axial_stiffness=[1.0, "2", 1.0]), r"Structure.axial_stiffness\[1\]: must hold numbers, got '2'"),
        (dict(members=[[0, 1, 2]]), r"Structure.members: expected shape \(n_members, 2\)"),
        (dict(members=[[0, 1], [1, 3]]), r"Structure.members\[1\]: refers to node 3, but node indices run 0..2"),
        (dict(members=[[0, 1], [-1, 2]]), r"Structure.members\[1\]: refers to node -1"),
        (dict(members=[[0, 1], [2, 2]]), r"Structure.members\[1\]: both ends are node 2"),
        (dict(members=[[0, 1], [1, 0]]), r"Structure.members\[1\]: duplicates member 0 \(nodes 0-1\)"),
        (dict(members=[[0, 1.5], [1, 2]]), r"Structure.members: node indices must be integers"),
        (dict(nodes=[[0, 0], [1, 0], [1, 0]]), r"Structure.members\[1\]: ends \(nodes 1 and 2\) coincide"),
        (dict(kind=["bar", "rope"]), r"Structure.kind\[1\]: unknown member kind 'rope'"),
        (dict(kind=["bar"]), r"Structure.kind: expected 2 entries"),
        (dict(axial_stiffness=[1.0, -2.0]), r"Structure.axial_stiffness\[1\]: must be positive, got -2.0"),
        (dict(axial_stiffness=[1.0, 0.0]), r"Structure.axial_stiffness\[1\]: must be positive, got 0.0"),
        (dict(axial_stiffness=[1.0, np.inf]), r"Structure.axial_stiffness\[1\]: non-finite value inf"),
        (dict(axial_stiffness=[1.0, 2.0, 3.0]), r"Structure.axial_stiffness: expected shape \(2,\), got \(3,\)"),
        (dict(axial_stiffness=None), r"Structure.axial_stiffness: give exactly one of axial_stiffness"),
        (dict(stiffness=[1.0, 1.0]), r"Structure.axial_stiffness: give exactly one of axial_stiffness"),
        (dict(axial_stiffness=None, stiffness=[1.0, -1.0]), r"Structure.stiffness\[1\]: must be positive"),
        (dict(rest_length=[1.0, 0.0]), r"Structure.rest_length\[1\]: must be positive, got 0.0"),
        (dict(rest_length=[1.0, -1.0]), r"Structure.rest_length\[1\]: must be positive"),
        (dict(rest_length=[1.0, 1.0], prestrain=[0, 0]), r"Structure.prestrain: give only one of"),
        (dict(prestrain=[0.0, -1.0]), r"Structure.prestrain\[1\]: must exceed -1"),
        (dict(prestress=[0.0, -3.0]), r"Structure.prestress\[1\]: compression -3.0 N reaches EA"),
        (dict(node_mass=[1.0, -0.1, 1.0]), r"Structure.node_mass\[1\]: must not be negative, got -0.1"),
        (dict(node_mass=[1.0, 1.0]), r"Structure.node_mass: expected shape \(3,\)"),
        (dict(fixed=np.zeros((3, 3), bool)), r"Structure.fixed: expected shape \(3, 2\)"),
        (dict(fixed=np.full((3, 2), 2)), r"Structure.fixed: must be boolean"),
    ],
)
def test_validation_messages(kw, pattern):
    with pytest.raises(tf.ValidationError, match=pattern) as info:
        make(**kw)
    assert isinstance(info.value, tf.TensfemError) and isinstance(info.value, ValueError)
    assert info.value.field.startswith("Structure")


def test_duplicates_allowed_when_asked():
    s = make(members=[[0, 1], [1, 0]], allow_duplicate_members=True)
    assert s.n_members == 2


def test_replace_revalidates():
    s = make()
    s2 = s.replace(node_mass=np.ones(3))
    assert np.all(s2.node_mass == 1) and np.all(s.node_mass == 0)
    with pytest.raises(tf.ValidationError, match="node_mass"):
        s.replace(node_mass=-np.ones(3))
