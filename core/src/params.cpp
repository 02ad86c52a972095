#include "fcmi/params.hpp"

#include <stdexcept>
#include <string>

#include "fcmi/number_text.hpp"

namespace fcmi {

void Validate(const MiParams& params, const ParamNames& names) {
  if (params.beams < 1 || params.beams > kMaxBeams) {
    throw std::invalid_argument(std::string(names.beams) + " must be in 1.." +
                                std::to_string(kMaxBeams) + ", got " +
                                std::to_string(params.beams));
  }
  if (!(params.ln_lambda > 0.0 && params.ln_lambda <= 700.0)) {
    throw std::invalid_argument(std::string(names.ln_lambda) + " must be in (0, 700], got " +
                                NumberText(params.ln_lambda));
  }
  if (!(params.p_unknown >= 0.0 && params.p_unknown <= 1.0)) {
    throw std::invalid_argument(std::string(names.p_unknown) + " must be in [0, 1], got " +
                                NumberText(params.p_unknown));
  }
}

}  // namespace fcmi
