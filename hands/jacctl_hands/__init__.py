"""jacctl's built-in hands, registered through entry points."""
