"""The `lab` subcommands, a module each: its settings (a dataclass, one line of help a field),
its job (`main`), and what it prints. `lab.cli` imports a module only when it is dispatched."""
