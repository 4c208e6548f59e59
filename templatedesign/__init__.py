"""templatedesign: template-based optimal design of underactuated robots."""
