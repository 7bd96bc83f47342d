"""tether command line and process orchestration."""
