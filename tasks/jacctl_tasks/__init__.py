"""jacctl's built-in writing tasks, registered through entry points."""
