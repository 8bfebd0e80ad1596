"""The model ladder's report (placeholder until the verdicts land)."""


def report(seeds, root, command, readme=None):
    return None
