#pragma once
// An analysis header (what run may include).
