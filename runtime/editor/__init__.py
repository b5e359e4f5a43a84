"""The graph editor: servolink edit GRAPH (docs/editor.md)."""
