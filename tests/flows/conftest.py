"""Fixtures of the flow and CLI tests."""

import pytest


@pytest.fixture
def one_line_error(capsys):
    """Run the CLI on ``argv`` and check the bad-input contract: exit 2, one line on stderr naming ``match``, no traceback."""
    from flows.cli import main

    def check(argv: list[str], match: str) -> str:
        code = main(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2, err
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert match in err, err
        return err

    return check
