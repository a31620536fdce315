"""How every drillsim command reports bad input: one line per problem, `drillsim: error: …`,
exit code 2, no traceback."""

import click


class UsageError(click.ClickException):
    exit_code = 2

    def show(self, file=None):
        click.echo(f"drillsim: error: {self.message}", err=True)


def fail(lines):
    """Raise UsageError with one line per problem (a string or a list of strings)."""
    text = "\n".join(lines) if isinstance(lines, (list, tuple)) else str(lines)
    raise UsageError(text.replace("\n", "\ndrillsim: error: "))
