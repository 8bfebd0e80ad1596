"""What the fast code is checked against: closed forms, a dense tensor reference, the paper's tables."""
