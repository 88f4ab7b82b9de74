"""The oracle DSL of Logical Program Policies: syntax, grammar, parser, compiler, kernel."""
