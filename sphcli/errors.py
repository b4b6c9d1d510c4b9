"""Exception types shared by the library; the CLI maps them to exit codes.

Exit codes (the same for every command):
0 success; 1 a comparison or a batch member failed; 2 bad input (usage, scenario, file);
3 the simulation diverged (stopped cleanly); 130 interrupted after a clean flush.
"""

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130


class SphcliError(Exception):
    """Base class: a message meant for the user, one line per problem."""

    exit_code = EXIT_BAD_INPUT


class InputError(SphcliError):
    """Bad input: a scenario, an override, a file that is not ours, an unwritable path."""

    exit_code = EXIT_BAD_INPUT


class OutputError(InputError):
    """Output cannot be written: an unwritable path, a full disk, a file size limit.
    `disk_full`: the reason is a full disk, a size limit or a quota (more space helps)."""

    exit_code = EXIT_BAD_INPUT
    disk_full = False


class ScenarioError(InputError):
    """A scenario failed validation. `problems` holds one line per error (all at once)."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))
