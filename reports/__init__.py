"""Campaign reports that open without the app (HTML with embedded charts)."""
