"""Named and grouped state variables: parsing, the dimensions each setting keeps, bad specs refused in one line."""

import pytest

from causalcore.data.variables import parse_variables, variables_from_spec


def test_a_spec_names_and_groups_dimensions_and_the_rest_are_their_own_variables():
    v = parse_variables("joints=0-2,light=4,wheels=5+7", 8)
    assert v.names == ("joints", "light", "wheels", "x3", "x6")
    assert v.dims == ((0, 1, 2), (4,), (5, 7), (3,), (6,))
    assert v.groups() == (0, 0, 0, 3, 1, 2, 4, 2)  # dimension d -> its variable
    assert v.n_dims == 8 and not v.identity()
    assert parse_variables(v.spec(), 8) == v == variables_from_spec(v.spec())


def test_without_a_spec_every_dimension_is_a_variable():
    v = parse_variables(None, 3)
    assert v.names == ("x0", "x1", "x2") and v.identity() and v.unnamed() and v.groups() == (0, 1, 2)
    assert parse_variables("a=0,b=1,c=2", 3).identity() and not parse_variables("a=0,b=1,c=2", 3).unnamed()


def test_suspects_by_name_or_index_and_the_dimensions_the_original_setting_keeps():
    v = parse_variables("pos=0,vel=1,light=2-3", 4)
    assert v.suspects("light") == (2,) and v.suspects("2") == (2,) and v.suspects("vel,light") == (1, 2)
    assert v.kept_dims((2,)) == (0, 1) and v.kept_dims((0,)) == (1, 2, 3)
    assert v.kept_names([1, 0, 1]) == ["pos", "light"]


@pytest.mark.parametrize(
    "spec, n, suspects, match",
    [
        ("pos=0,vel=0", 2, None, "dimension 0 is in both 'pos' and 'vel' (groups must not overlap)"),
        ("a=0-2,b=2-3", 4, None, "dimension 2 is in both 'a' and 'b'"),
        ("pos=0,pos=1", 2, None, "'pos' is named twice"),
        ("pos", 2, None, "is not NAME=DIMS"),
        ("1x=0", 2, None, "is not NAME=DIMS"),
        ("pos=5", 2, None, "names dimension 5, but the observation has 2"),
        ("pos=a", 2, None, "dimensions are an index, a range i-j or a list i+j+k"),
        ("pos=2-1", 3, None, "covers no dimension"),
        ("x1=0", 2, None, "clashes with an unnamed dimension's default name"),
        (None, 3, "5", "suspect index 5 is out of range: the state has 3 variables"),
        (None, 3, "-1", "suspect index -1 is out of range"),
        ("pos=0,vel=1", 2, "speed", "unknown variable 'speed'"),
        (None, 2, "0,1", "every variable is a suspect"),
        (None, 2, " ", "--suspect needs at least one variable"),
    ],
)
def test_bad_specs_and_suspects_are_refused(spec, n, suspects, match):
    with pytest.raises(ValueError) as err:
        v = parse_variables(spec, n)
        v.suspects(suspects)
    assert match in str(err.value) and "\n" not in str(err.value), str(err.value)
