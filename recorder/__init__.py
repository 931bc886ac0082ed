"""The bridge's recorder: every message on the field's topics into Postgres, with link
statistics (``troublemaker bridge``)."""
