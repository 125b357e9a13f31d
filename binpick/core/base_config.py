"""The base of every typed config: unknown keys are an error, and every float is finite."""

from pydantic import BaseModel, ConfigDict


class Strict(BaseModel):
    # inf and nan would overflow a step count or pass for "could not fit".
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)
