"""jacctl's built-in estimators, controllers and sensors, registered through entry points."""
