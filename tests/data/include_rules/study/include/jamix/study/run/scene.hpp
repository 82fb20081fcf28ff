#pragma once
// A run header (the target of the forbidden includes).
