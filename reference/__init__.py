"""What the fast code is checked against: closed forms, a dense tensor reference, independent peers (not installed)."""
